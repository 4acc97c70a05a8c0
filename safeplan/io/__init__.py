"""File formats: scenario files (sensed features) and shared JSON/YAML reading."""
