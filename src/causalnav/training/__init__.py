"""causalnav.training"""
