"""Certificates recomputed in NumPy: the verdict, the checks, switching monodromy, from the numbers;
the event model and its interpreter; the network certificate, a room of its own (``certificate.network``).
"""
