"""Offline analysis of recordings: the numbers (analyze), the figures (plots, matplotlib) and
the self-contained HTML report (html)."""
