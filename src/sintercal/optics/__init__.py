"""sintercal.optics"""
