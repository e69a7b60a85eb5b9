"""Scenario files shipped with the package (``load_scenario("paper")``)."""
