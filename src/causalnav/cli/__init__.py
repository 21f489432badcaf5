"""causalnav.cli"""
