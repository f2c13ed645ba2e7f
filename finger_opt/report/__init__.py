"""Presentation: tables, JSON and drawings of analysis results (compute happens elsewhere)."""
