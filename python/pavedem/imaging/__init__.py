"""pavedem.imaging"""
