"""causalnav.models"""
