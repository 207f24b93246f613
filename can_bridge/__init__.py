"""CAN edge of the bench: DBC codec with AUTOSAR E2E, buses, plant gateway, controller node."""
