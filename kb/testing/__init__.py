"""What tests and benchmarks compare the reasoner with: synthetic scenes and a numpy reference.

Not used by the reasoner or the service; shipped so that anyone can reproduce the checks.
"""
