"""The navigator learning inside game-play: DAgger over batched games with mixed partners and schedules
(``gameplay train dagger``)."""
