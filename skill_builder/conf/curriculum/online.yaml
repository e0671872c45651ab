rule: online
