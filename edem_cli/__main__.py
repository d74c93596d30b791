from edem_cli.cli import main

main()
