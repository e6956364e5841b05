"""Test doubles: fake VLM provider servers, decision contexts."""
