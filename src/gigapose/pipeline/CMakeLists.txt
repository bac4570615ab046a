# Layer 'pipeline': see docs/ARCHITECTURE.md.
