"""Reports: the controller comparison, the seed simulation project and Monte-Carlo campaign summaries."""
