"""The evaluation harness: ``goanav bench`` runs scenarios x planners x seeded runs and
writes episodes.jsonl, summary.csv, report.md and figures (docs/evaluation.md)."""
