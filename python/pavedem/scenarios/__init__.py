"""pavedem.scenarios"""
