"""A test-only effect implementation that counts how often it is built."""

BUILT = []


class Probe:
    def __init__(self, params, case):
        BUILT.append(case.name)
