"""Test doubles that posectl's own tests, and anyone testing code built on posectl, can use.

:mod:`posectl.testing.coppeliasim` is a test double of CoppeliaSim: a real ZMQ server
speaking the remote API's protocol 2, with a simulated Pioneer P3DX.
"""
