# Test suites are added below as they exist.
