"""Adapters that wrap the galloping power-line model as pythonfmu FMUs."""
