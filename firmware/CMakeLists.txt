# Pressure-board firmware (ATmega328P): not built yet.
