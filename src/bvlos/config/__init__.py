"""Configuration: the area file read into frozen dataclasses (parameters, rules, risk, flight), every problem
named by its key."""
