"""The crawl gait. For now: the static-stability geometry it stands on."""
