from allibot.cli.app import main

main()
