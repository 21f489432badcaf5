"""causalnav.worlds"""
