"""groundstation.tui"""
