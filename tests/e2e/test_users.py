"""End to end in a real browser: an admin creates a user through the form (the server's field
error first), the user logs in, an edit from a stale copy is refused (Reload), the admin
deactivates them and their open session ends; a technician creates an API token, sees its
secret once, uses it against the API and revokes it, after which it is refused."""

import re
import secrets

from playwright.sync_api import Page, expect

from tests.e2e.conftest import TOKEN_KEY, log_in, new_context

PASSWORD = "correct horse battery staple"


def test_admin_creates_a_user_and_deactivating_them_ends_their_session(page_as, browser,
                                                                        live_server):
    admin, _ = page_as("admin")
    admin.get_by_role("navigation", name="Main").get_by_role("link", name="Users").click()
    expect(admin.get_by_role("heading", name="Users", level=1)).to_be_visible()

    email = f"new-{secrets.token_hex(4)}@lab.example"
    form = admin.get_by_role("region", name="New user")
    form.get_by_label("Email").fill(email.upper())
    form.get_by_label("Role").select_option("reviewer")
    form.get_by_label("Password").fill("too-short")
    form.get_by_role("button", name="Create user").click()
    # the server's message, at the field it names
    expect(form.get_by_role("alert")).to_contain_text("The user was not created")
    expect(admin.locator("#new-user-password-error")).to_have_text(
        "must have at least 12 characters (this one has 9)")
    expect(form.get_by_label("Password")).to_have_attribute("aria-invalid", "true")

    form.get_by_label("Password").fill(PASSWORD)
    form.get_by_role("button", name="Create user").click()
    expect(admin.get_by_role("status").filter(has_text=email)).to_contain_text(
        "was created (Reviewer); they can log in now")
    expect(form.get_by_label("Email")).to_have_value("")
    admin.get_by_label("Search").fill(email)
    row = admin.get_by_role("row", name=re.compile(re.escape(email)))
    expect(row).to_have_count(1)
    expect(row.get_by_label(f"Role of {email}")).to_have_value("reviewer")
    expect(row.get_by_label(f"{email} is active")).to_be_checked()

    # the new user logs in, in a browser of their own (the email as stored: lower case)
    context = new_context(browser, live_server)
    try:
        user = context.new_page()
        log_in(user, email, PASSWORD)
        expect(user.get_by_role("heading", name="Coil systems", level=1)).to_be_visible()
        expect(user.get_by_text(f"{email} (reviewer)")).to_be_visible()
        # not an admin: no Users link
        expect(user.get_by_role("navigation", name="Main").get_by_role(
            "link", name="Users")).to_have_count(0)

        # an edit from a stale copy (another admin saved first) is refused; Reload shows theirs
        token = admin.evaluate("key => sessionStorage.getItem(key)", TOKEN_KEY)
        auth = {"Authorization": f"Bearer {token}"}
        found = admin.request.get("/api/v1/users", params={"q": email}, headers=auth).json()
        [stored] = found["items"]
        changed = admin.request.patch(f"/api/v1/users/{stored['id']}", headers=auth, data={
            "version": stored["version"], "role": "signer"})
        assert changed.ok, changed.text()
        row.get_by_label(f"{email} is active").uncheck()
        admin.get_by_role("button", name=f"Save {email}").click()
        alert = admin.get_by_role("alert").filter(has_text=f"{email} was not saved")
        expect(alert).to_contain_text(f"version: user {stored['id']} was changed by someone else")
        alert.get_by_role("button", name="Reload").click()
        expect(row.get_by_label(f"Role of {email}")).to_have_value("signer")
        expect(row.get_by_label(f"{email} is active")).to_be_checked()

        # the admin deactivates them: warned first, then saved
        row.get_by_label(f"{email} is active").uncheck()
        expect(admin.get_by_text("Deactivating logs the user out at once")).to_be_visible()
        admin.get_by_role("button", name=f"Save {email}").click()
        expect(admin.get_by_role("status").filter(has_text=email)).to_contain_text(
            f"{email}: Saved.")
        expect(row.get_by_label(f"{email} is active")).not_to_be_checked()

        # their open session is refused at once: a reload lands on the login page
        user.reload()
        expect(user).to_have_url(re.compile(r"/login$"))
        expect(user.get_by_role("status")).to_contain_text("Your session has ended")
        log_in(user, email, PASSWORD)
        expect(user.get_by_role("alert")).to_contain_text("incorrect email or password")
    finally:
        context.close()


def test_a_technician_creates_uses_and_revokes_an_api_token(page: Page):
    page.context.grant_permissions(["clipboard-read", "clipboard-write"])
    page.goto("/")
    page.get_by_role("navigation", name="Main").get_by_role("link", name="API tokens").click()
    expect(page.get_by_role("heading", name="My API tokens", level=1)).to_be_visible()

    name = f"nightly export {secrets.token_hex(3)}"
    form = page.get_by_role("region", name="New API token")
    # at most the technician's own role, or auditor (read-only)
    role = form.get_by_label("Role")
    expect(role).to_have_value("technician")
    assert role.locator("option").evaluate_all("os => os.map(o => o.value)") == [
        "technician", "auditor"]
    form.get_by_label("Name").fill(name)
    form.get_by_label("Expires in").select_option("30")
    form.get_by_role("button", name="Create token").click()

    box = page.get_by_role("region", name=f"The secret of “{name}”")
    expect(box).to_contain_text("Copy it now: it will not be shown again.")
    secret = box.get_by_label("Secret", exact=True).input_value()
    assert secret.startswith("glt_") and len(secret) > 40
    box.get_by_role("button", name="Copy").click()
    expect(box.get_by_role("status")).to_have_text("Copied to the clipboard.")
    assert page.evaluate("navigator.clipboard.readText()") == secret

    listed = page.get_by_role("region", name="Your tokens")
    row = listed.get_by_role("row", name=re.compile(re.escape(name)))
    expect(row).to_contain_text("Technician")
    expect(row).to_contain_text("Active")
    expect(row).to_contain_text("never")

    # the secret works against the API, as the technician
    auth = {"Authorization": f"Bearer {secret}"}
    me = page.request.get("/api/v1/auth/me", headers=auth)
    assert me.status == 200 and me.json()["role"] == "technician"
    assert page.request.get("/api/v1/coil-systems", headers=auth).status == 200

    # shown once: after a reload the secret is gone, and the token shows its last use
    page.reload()
    expect(page.get_by_label("Secret", exact=True)).to_have_count(0)
    assert secret not in page.content()
    expect(row).not_to_contain_text("never")

    # revoking asks first; Cancel keeps it
    row.get_by_role("button", name=f"Revoke {name}").click()
    confirm = row.get_by_role("group", name=f"Confirm revoking {name}")
    expect(confirm).to_contain_text("Programs using it are refused at once")
    confirm.get_by_role("button", name="Cancel").click()
    expect(row).to_contain_text("Active")
    row.get_by_role("button", name=f"Revoke {name}").click()
    row.get_by_role("group", name=f"Confirm revoking {name}").get_by_role(
        "button", name="Yes, revoke").click()
    expect(row).to_contain_text("Revoked")
    expect(row.get_by_role("button", name=f"Revoke {name}")).to_have_count(0)

    refused = page.request.get("/api/v1/auth/me", headers=auth)
    assert refused.status == 401
    assert refused.json() == {"detail": "invalid, expired or revoked token"}
