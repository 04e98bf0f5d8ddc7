"""pavedem.gan"""
