"""causalnav.data"""
