"""causalnav.sim"""
