"""Console entry points (epg-record, epg-train, epg-eval, epg-adapt, epg-view)."""
