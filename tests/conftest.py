"""Shared test configuration: the ``pytester`` fixture tests the eqcheck plugin in a subprocess."""

pytest_plugins = ["pytester"]
