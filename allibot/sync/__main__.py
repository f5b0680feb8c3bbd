from allibot.sync.catch_up import main

main()
