"""pavedem.database"""
