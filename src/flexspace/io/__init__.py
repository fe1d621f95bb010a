"""Scenario files, result files and figures: reading and writing what a user gives and gets."""
