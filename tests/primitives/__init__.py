"""Tests of the primitive table and its implementations."""
