"""viser replay of epg-lerobot run logs (`epg-view RUN.mcap`)."""
