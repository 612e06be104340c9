"""groundstation.link"""
