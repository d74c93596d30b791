from edem_cli.entry import main

main()
