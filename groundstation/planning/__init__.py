"""groundstation.planning"""
