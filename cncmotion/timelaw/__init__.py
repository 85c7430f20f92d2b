"""timelaw"""
