"""causalnav.expert"""
