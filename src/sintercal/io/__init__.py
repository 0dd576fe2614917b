"""sintercal.io"""
