"""causalnav.weather"""
