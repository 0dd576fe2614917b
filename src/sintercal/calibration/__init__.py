"""sintercal.calibration"""
