"""nearlimits storage: every file format and on-disk store (core never touches files).

Readers turn a missing, unreadable or malformed file into a NearLimitsError naming the file and
what is wrong; writers are atomic (a temporary file renamed into place).
"""
