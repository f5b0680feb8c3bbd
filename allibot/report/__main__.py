from allibot.report.study import main

main()
