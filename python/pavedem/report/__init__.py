"""pavedem.report"""
