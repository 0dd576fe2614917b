"""sintercal.report"""
