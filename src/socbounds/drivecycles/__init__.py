"""drivecycles"""
