"""The bus room: the Dynamixel, mock and simulation backends (the servo models they speak to are
`robotd.servos`)."""
