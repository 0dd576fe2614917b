"""sintercal.engine"""
