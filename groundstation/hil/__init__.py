"""groundstation.hil"""
