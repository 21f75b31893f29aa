"""Simulation: integration, scenarios, closed-loop harness, metrics and Monte-Carlo campaigns."""
