"""Shipped diagrams, parts and parameter files (package data of `legcosim`)."""
