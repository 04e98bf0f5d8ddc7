"""pavedem.shape"""
