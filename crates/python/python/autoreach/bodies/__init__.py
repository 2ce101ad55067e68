"""Bodies written in Python that autoreach's runtime can drive."""
