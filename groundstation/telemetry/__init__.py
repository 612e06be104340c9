"""groundstation.telemetry"""
