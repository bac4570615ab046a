# Layer 'retrieval': see docs/ARCHITECTURE.md.
